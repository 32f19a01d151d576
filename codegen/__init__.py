"""Code generation: from derive/'s expressions to the committed generated/ folder."""
