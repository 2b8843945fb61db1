"""Where runs write: run folders and their manifests, figures, rerun recordings, the viewer."""
