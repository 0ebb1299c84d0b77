"""Process models underneath every stage: linear plants, controllers and cascades."""
