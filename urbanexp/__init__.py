"""urbanexp: deep-RL urban driving experiments on highway-env, Ray and MLflow."""

from urbanexp.platform.numerics import pin_onednn_isa

pin_onednn_isa()  # before torch's first convolution: the same arithmetic on AVX2 and AVX-512 CPUs

__version__ = "0.1.0"
