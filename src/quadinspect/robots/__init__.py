"""Robot specs: the Go2 target and the expert robots. Model files come from installed packages."""
