"""hristudy framework core."""
