"""ncnn adapters for learned stages that ship their weights inside a registry package (super-resolution)."""
