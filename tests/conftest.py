import jax

# float64 everywhere: the accuracy targets of the tests (1e-10 .. 1e-12 relative) need it.
jax.config.update("jax_enable_x64", True)
