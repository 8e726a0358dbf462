"""The stage readers: the only code that turns a Usd.Stage into probes and surfaces."""
