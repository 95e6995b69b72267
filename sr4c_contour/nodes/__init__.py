"""One thin module per executable: convert, call the core, convert back, publish."""
