"""The feasibility report and the figures: renderers of computed results."""
