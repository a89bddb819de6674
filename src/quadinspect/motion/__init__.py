"""Motion clips: format, importers, expert capture controllers, retargeting, gait statistics."""
