"""drakeiso: simulation, identification and diagnosis of base-isolated structures on Drake."""
__version__ = "0.1.0"
