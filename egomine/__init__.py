"""egomine: mine graspable and functional affordance masks from egocentric video."""

__version__ = "0.1.0"
