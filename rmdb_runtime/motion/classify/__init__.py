"""Motion classification: features, Bag-of-motion-features, Match Web, their evaluation.

Thesis 3.3, 3.4.1-3.4.2, 4.1: spatio-temporal features, the Bag-of-motion-features with temporal pyramids, Match Web's DP matching, and their evaluation."""
