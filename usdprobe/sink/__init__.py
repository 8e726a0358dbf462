"""What writes: the binding author, texture files and the output layers (USD out)."""
