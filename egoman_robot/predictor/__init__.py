"""The EgoMAN model: the reasoning module (a backbone and the trajectory-token heads), the
motion expert (flow matching), training, prediction into the official result records, and the
paper's evaluation metrics."""
