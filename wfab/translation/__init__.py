"""Translation from intent to process: model kinds, the model library and its built-in models, lookup tables, the
resolver, definedness checks and the calibration data behind the models."""
