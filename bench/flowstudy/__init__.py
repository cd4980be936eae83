"""Table III at CPU scale: the parts of bench/results_flow.py."""
