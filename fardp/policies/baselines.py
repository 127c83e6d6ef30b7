"""Section ``baselines`` of an experiment config: one typed sub-config per registered method that declares one
(``MethodSpec.config``), stored verbatim with every checkpoint like every other section (override e.g.
``baselines.dp.ddim_steps=16``).

The section is built from the registry, not written out here: a method's folder brings its section with it.
It reads like a dataclass (``cfg.baselines.dp.ddim_steps``) and loads like one (an unknown method or key is a
:class:`~fardp.config.ConfigError` naming it; a method missing from a stored config gets its defaults, so a
run folder written before a method existed still loads).
"""
from __future__ import annotations

from fardp.config import ConfigError, from_dict


def section_classes() -> dict:
    """Method name -> the config dataclass of its section, for every registered method that has one."""
    from fardp.policies import registry

    classes = {name: registry.config_class(name) for name in registry.method_names()}
    return {name: cls for name, cls in classes.items() if cls is not None}


class BaselinesConfig(dict):
    """Method name -> that method's config (a dataclass instance); attribute access reads a section."""

    def __init__(self, sections: dict | None = None):
        super().__init__({name: cls() for name, cls in section_classes().items()})
        self.update(sections or {})

    def __getattr__(self, name: str):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"no config section baselines.{name} (sections: {', '.join(self)})") from None

    @classmethod
    def from_config_dict(cls, data: dict, prefix: str = "baselines.") -> "BaselinesConfig":
        """The hook :func:`fardp.config.from_dict` calls for this section (``prefix`` names it in errors)."""
        classes = section_classes()
        if not isinstance(data, dict):
            raise ConfigError(f"{prefix.rstrip('.')}: expected a mapping, got {data!r}")
        unknown = sorted(set(data) - set(classes))
        if unknown:
            raise ConfigError(f"unknown config key {prefix}{unknown[0]} (valid keys under {prefix.rstrip('.')}: "
                              f"{', '.join(sorted(classes))})")
        return cls({name: value if isinstance(value, classes[name]) else
                    from_dict(classes[name], value, prefix=f"{prefix}{name}.") for name, value in data.items()})
