"""Reports: built only from what MLflow holds (episode records and run metadata)."""
