"""Metrics, the evaluation loop, predictors (model, constant velocity), benchmark tables, the
paper reproduction, figures and plots."""
