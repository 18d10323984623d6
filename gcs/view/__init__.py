"""The operator's view: dashboard, terminal, figures, replay."""
