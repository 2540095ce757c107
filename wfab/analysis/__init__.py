"""What kernels and the oracle need to know of a design: the attributes it holds, attribute requests, the numpy
reference evaluator and how deep fields depend on the depth."""
