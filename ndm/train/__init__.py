"""Training: the staged (MSL) schedule, the data of one stage, the loop and its checkpoints."""
