"""Live updates: the notice-driven engine and the functions the usdview plugin calls."""
