"""The engine: the compiled trial kernels, the random streams they draw from, chunked runs and
sharding over local devices. Imports the model, never the studies or IO."""
