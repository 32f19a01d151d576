"""Reading a TOML file (a config or a plant set file) into a dict: every failure (missing,
a directory, unreadable, not UTF-8, not TOML, nested too deep) a ConfigError naming the file."""
import tomllib
from pathlib import Path

from codegen.config_fields import ConfigError


def parse_toml(text: str, source: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError([f"{source}: expected valid TOML, got a syntax error: {err}"], source) from None
    except RecursionError:  # tomllib parses nested arrays and inline tables recursively
        raise ConfigError([f"{source}: expected a config of numbers, strings and short lists, got arrays or "
                           "inline tables nested too deep for the TOML parser (hundreds of levels)"], source) from None


def decode(raw: bytes, source: str) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError([f"{source}: expected a UTF-8 TOML file, got undecodable bytes ({err})"],
                          source) from None


def read_toml_file(path: Path, source: str, what: str = "config file") -> dict:
    return parse_toml(decode(read_bytes(path, source, what), source), source)


def read_bytes(path: Path, source: str, what: str = "config file") -> bytes:
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise ConfigError([f"{source}: expected an existing {what}, got no such file"], source) from None
    except IsADirectoryError:
        raise ConfigError([f"{source}: expected a {what}, got a directory"], source) from None
    except OSError as err:
        raise ConfigError([f"{source}: expected a readable {what}, got {err.strerror}"], source) from None
