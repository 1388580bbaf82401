"""hapjax: JAX Monte-Carlo engine for touch-attention models of active haptic exploration."""
__version__ = "0.1.0"
