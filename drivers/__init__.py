"""Device adapters: one Protocol per family, a config class per device, an explicit registry.

Device configs import no SDK; a driver is built from its config by `drivers.registry.make`.
"""
