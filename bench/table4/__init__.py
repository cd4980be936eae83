"""Table IV at CPU scale, in parts; `bench/results_gesture.py` is its command."""
