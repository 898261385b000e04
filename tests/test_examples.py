"""Every public function, class and method has an ``Examples`` section (run as doctests by
``pytest --doctest-modules``, see pyproject), as issue 15 asks."""

import inspect

import pytest

import geom
import geom.dask
import geom.testing
import geom.validation
import sim

MODULES = {"geom": geom, "sim": sim, "geom.testing": geom.testing,
           "geom.validation": geom.validation, "geom.dask": geom.dask}


def _has_examples(obj):
    doc = inspect.getdoc(obj) or ""
    return "\nExamples\n--------\n" in doc


def _public_callables():
    seen = set()
    for module_name, module in MODULES.items():
        for name in module.__all__:
            obj = getattr(module, name)
            if inspect.ismodule(obj) or not callable(obj) or id(obj) in seen:
                continue
            seen.add(id(obj))
            yield f"{module_name}.{name}", obj
            if not inspect.isclass(obj):
                continue
            for attribute, value in vars(obj).items():
                if attribute.startswith("_") or isinstance(value, property):
                    continue  # properties are documented as attributes
                if isinstance(value, (staticmethod, classmethod)):
                    value = value.__func__
                if callable(value):
                    yield f"{module_name}.{name}.{attribute}", value


def test_every_public_callable_has_examples():
    missing = [name for name, obj in _public_callables() if not _has_examples(obj)]
    assert not missing, "no Examples section: " + ", ".join(missing)


@pytest.mark.parametrize("name", ["geom.Sphere", "sim.step"])
def test_the_check_sees_examples(name):
    module, attribute = name.split(".")
    assert _has_examples(getattr(MODULES[module], attribute))
