"""The robot's behaviour: an XABSL-like option graph (option_graph.py) and its options."""
