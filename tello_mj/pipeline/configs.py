"""Config files: the fields of a frozen config dataclass (train_jax.train.TrainConfig,
tello_mj.pipeline.dagger.DaggerConfig) as JSON or TOML, checked field by field. A run's own record
serves as one: a file whose top level holds an object `config` (a trained model's model.json,
dagger.json) gives that object, so `--config runs/x/model.json` repeats run x."""

import dataclasses
import json
import pathlib
import types
import typing


class ConfigError(ValueError):
  """A config file that cannot be read, or a field that is not one of the config's or of its type."""


def read(path: pathlib.Path) -> dict:
  """The fields a config file holds (.toml: TOML, anything else: JSON)."""
  path = pathlib.Path(path)
  try:
    text = path.read_text()
  except OSError as e:
    raise ConfigError(f"--config {path}: {e.strerror or e}") from None
  try:
    if path.suffix == ".toml":
      import tomllib  # Python 3.11+
      fields = tomllib.loads(text)
    else:
      fields = json.loads(text)
  except ImportError:
    raise ConfigError(f"--config {path}: TOML needs Python 3.11 or newer; write the fields as JSON") from None
  except ValueError as e:
    raise ConfigError(f"--config {path}: not valid {'TOML' if path.suffix == '.toml' else 'JSON'} ({e})") from None
  if isinstance(fields, dict) and isinstance(fields.get("config"), dict):
    fields = fields["config"]  # a run's record: its config
  if not isinstance(fields, dict):
    raise ConfigError(f"--config {path}: expected an object of config fields, got {type(fields).__name__}")
  return fields


def build(cls, fields: dict, where: str = "", base=None):
  """`cls(**fields)`, each field checked against its annotation (nested dataclasses from objects,
  over the field's default; tuples from lists), or `base` with `fields` replaced; ConfigError naming
  the first field that is unknown or of another type, and the dataclass's own checks as ConfigError too."""
  known = {f.name: f for f in dataclasses.fields(cls)}
  unknown = sorted(set(fields) - set(known))
  if unknown:
    raise ConfigError(f"unknown field '{where}{unknown[0]}' of {cls.__name__}; its fields: {', '.join(known)}")
  values = {name: _value(known[name], value, f"{where}{name}") for name, value in fields.items()}
  try:
    return cls(**values) if base is None else dataclasses.replace(base, **values)
  except (TypeError, ValueError) as e:
    raise ConfigError(f"{cls.__name__}: {e}") from None


def _value(field: dataclasses.Field, value, name: str):
  """`value` as `field` wants it."""
  kind = field.type
  if dataclasses.is_dataclass(kind):
    if isinstance(value, kind):
      return value
    if not isinstance(value, dict):
      raise ConfigError(f"field {name!r} must be an object of {kind.__name__} fields, got {value!r}")
    base = field.default if isinstance(field.default, kind) else None
    return build(kind, value, f"{name}.", base)
  return _typed(kind, value, name)


def _typed(kind, value, name: str):
  """`value` as a field of type `kind` wants it."""
  options = typing.get_args(kind) if typing.get_origin(kind) in (types.UnionType, typing.Union) else ()
  if options:
    if value is None and type(None) in options:
      return None
    return _typed(next(o for o in options if o is not type(None)), value, name)
  base = typing.get_origin(kind) or kind
  ok = {bool: lambda v: isinstance(v, bool),
        int: lambda v: isinstance(v, int) and not isinstance(v, bool),
        float: lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
        str: lambda v: isinstance(v, str),
        tuple: lambda v: isinstance(v, (list, tuple))}.get(base, lambda v: True)
  if not ok(value):
    raise ConfigError(f"field {name!r} must be {getattr(base, '__name__', base)}, got {value!r}")
  if base is float:
    return float(value)
  if base is tuple:
    return tuple(tuple(v) if isinstance(v, list) else v for v in value)
  return value


def fields_of(config) -> dict:
  """A config's fields as a file holds them (nested dataclasses as objects, tuples as lists)."""
  return json.loads(json.dumps(dataclasses.asdict(config)))
