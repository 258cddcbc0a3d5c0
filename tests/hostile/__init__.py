"""The hostile-input suite: broken, mislabelled and malicious inputs of every reader."""
