"""For people: explain a prim's selection, a preview layer, pictures and radiance."""
