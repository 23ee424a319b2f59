"""One torch thread for every test: the networks here are small, where a second thread
costs more than it gains, and the suite must leave the machine's other core alone."""
import torch

torch.set_num_threads(1)
