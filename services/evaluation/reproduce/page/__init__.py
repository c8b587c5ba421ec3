"""The results page (docs/results.md) from the stage records alone: ``results`` writes it, ``parts``
holds its tables and sections, ``curve`` the demonstrations curve."""
