"""What is run and compared: the paper reproduction, tuning, benchmarks."""
