"""Robot description, configuration, launch-free runner, bag recorder, analysis CLI."""
