"""The ground layer: errors, strict configs, registries, seeding, Ray execution and tracking."""
