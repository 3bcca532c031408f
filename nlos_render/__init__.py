"""nlos_render: scenes, spot profiles, targets, transport, noise and the nlos-render CLI."""

__version__ = "0.1.0"
