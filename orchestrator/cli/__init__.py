"""The `quadcosim` command line and the README's generated tables."""
