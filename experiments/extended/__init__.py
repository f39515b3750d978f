"""The extended method beyond the paper: its verifiers, trained on views the testbed renders."""
