"""Vehicle models: REMUS 100 after Fossen (2021)."""
