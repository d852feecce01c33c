"""Metrics, the paper's study, the robustness study and their figures."""
