"""Each surface type's fitting rules, one entry per type of :mod:`meshmap.surfaces`.

A :class:`FittingRules` entry holds what ``meshmap.fitting`` knows about one type:

* its candidate **variants** (:class:`~meshmap.fitting.families.Family`: circular and elliptic,
  with their constraints, pose freedoms, units, first guesses and whether they are axial);
* its **standard form** (:class:`~meshmap.fitting.orientation.StandardForm`: the order of the
  semi-axes, the sense of z, where the centre slides, the x axis), which
  :func:`~meshmap.fitting.pipeline.canonical` applies to the winning fit;
* its **estimator** (:mod:`~meshmap.fitting.standard`): parameters from points in standard
  position;
* its **sampler** (:class:`~meshmap.fitting.synthetic.Sampler`): synthetic clouds with a
  known truth, and their default patch.

Each family also has a name (:data:`FAMILY_NAMES`), so that ``meshmap fit --type`` can fit
one family alone (:func:`resolve`).

What is a fact of the surface itself (its parameters, which default to which, the coordinate
each parameter goes with in its equation) is on its Shape class. Adding a type takes its
module in :mod:`meshmap.surfaces` and one entry in :data:`RULES`.
"""

from __future__ import annotations

from dataclasses import dataclass

from meshmap.fitting.families import (
    Family,
    guess_cone,
    guess_cylinder,
    guess_ellipsoid,
    guess_hyperbolic_paraboloid,
    guess_hyperboloid_one,
    guess_hyperboloid_two,
    guess_paraboloid,
    guess_plane,
    guess_sphere,
    guess_torus,
)
from meshmap.fitting.orientation import (
    SWAP_XY,
    SWAP_XY_FLIP_Z,
    StandardForm,
    foot_of_centroid,
    nearest_axis_point,
    sort_axes,
    swap_ab,
    x_longest_spread,
    x_positive,
    x_towards_data,
    z_positive,
    z_through_data,
    z_towards_data,
)
from meshmap.fitting.standard import AxisForm, Estimator, SphereRadius, TorusRadii
from meshmap.fitting.synthetic import (
    Sampler,
    sample_cone,
    sample_cylinder,
    sample_ellipsoid,
    sample_hyperbolic_paraboloid,
    sample_hyperboloid_one,
    sample_hyperboloid_two,
    sample_paraboloid,
    sample_plane,
    sample_sphere,
    sample_torus,
    tube_inside,
)


@dataclass(frozen=True, eq=False)
class FittingRules:
    """Everything ``meshmap.fitting`` knows about one surface type.

    Attributes
    ----------
    variants : tuple of Family
        The candidate families of the type, simplest first (all of one ``kind``).
    form : StandardForm
        The rules of the standard form.
    estimator : Estimator or None
        Parameters from points in standard position (None: the type has no parameters).
    sampler : Sampler
        Synthetic clouds of the type.
    """

    variants: tuple[Family, ...]
    form: StandardForm
    estimator: Estimator | None
    sampler: Sampler

    def __post_init__(self) -> None:
        kinds = {f.kind for f in self.variants}
        if len(kinds) != 1:
            raise ValueError(f"the variants of one entry must share their kind, got {kinds}")

    @property
    def kind(self) -> str:
        """The surface type (a :data:`meshmap.surfaces.SURFACES` name)."""
        return self.variants[0].kind


#: Turning about z (sliding along z) leaves the surface as it is.
_AXIAL = (True, True, False)
_SLIDE = (True, True, False)
#: Slopes do not scale with the length unit; a paraboloid's a scales with its square root.
_SLOPES = {"a": 0.0, "b": 0.0}
_ROOTS = {"a": 0.5, "b": 0.5}
#: Default patches: all the way round the axis, or a hemisphere about +z.
_AROUND = {"coverage": 360.0, "azimuth": 0.0}
_CAP = {"coverage": 180.0, "cap_direction": (0.0, 0.0, 1.0)}

_ENTRIES = (
    FittingRules(
        (Family("plane", "plane", (), rotation_free=_AXIAL,
                translation_free=(False, False, True), guess=guess_plane, axial=False),),
        StandardForm(z_axis=z_positive, centre=foot_of_centroid, x_axis=x_longest_spread),
        None,
        Sampler(sample_plane, lambda p: {**_AROUND, "radius": 1.0}),
    ),
    FittingRules(
        (Family("sphere", "sphere", ("R",), rotation_free=(False, False, False),
                guess=guess_sphere, axial=False),),
        StandardForm(z_axis=z_through_data),
        SphereRadius(),
        Sampler(sample_sphere, lambda p: dict(_CAP)),
    ),
    FittingRules(
        (Family("spheroid", "ellipsoid", ("a", "c"), ties={"b": "a"}, rotation_free=_AXIAL,
                guess=guess_ellipsoid, variant="spheroid"),
         Family("ellipsoid", "ellipsoid", ("a", "b", "c"), guess=guess_ellipsoid,
                variant="triaxial", axial=False)),
        StandardForm(order=sort_axes, z_axis=z_towards_data, x_axis=x_positive),
        AxisForm(equal_axes=("a", "b", "c")),
        Sampler(sample_ellipsoid, lambda p: dict(_CAP)),
    ),
    FittingRules(
        (Family("circular cylinder", "cylinder", ("a",), ties={"b": "a"}, rotation_free=_AXIAL,
                translation_free=_SLIDE, guess=guess_cylinder, variant="circular"),
         Family("elliptic cylinder", "cylinder", ("a", "b"), translation_free=_SLIDE,
                guess=guess_cylinder, variant="elliptic")),
        StandardForm(order=swap_ab(SWAP_XY), z_axis=z_positive, centre=nearest_axis_point,
                     x_axis=x_positive),
        AxisForm(drop_equal_b=True),
        Sampler(sample_cylinder, lambda p: {**_AROUND, "length": 2 * max(p["a"], p["b"])}),
    ),
    FittingRules(
        (Family("circular cone", "cone", ("a",), ties={"b": "a"}, rotation_free=_AXIAL,
                units=_SLOPES, guess=guess_cone, variant="circular"),
         Family("elliptic cone", "cone", ("a", "b"), units=_SLOPES, guess=guess_cone,
                variant="elliptic")),
        StandardForm(order=swap_ab(SWAP_XY), z_axis=z_towards_data, x_axis=x_positive),
        AxisForm(drop_equal_b=True),
        Sampler(sample_cone, lambda p: {**_AROUND, "z_range": (0.3, 1.3)}),
    ),
    FittingRules(
        (Family("circular paraboloid", "paraboloid", ("a",), ties={"b": "a"},
                rotation_free=_AXIAL, units=_ROOTS, guess=guess_paraboloid,
                variant="circular"),
         Family("elliptic paraboloid", "paraboloid", ("a", "b"), units=_ROOTS,
                guess=guess_paraboloid, variant="elliptic")),
        StandardForm(order=swap_ab(SWAP_XY), x_axis=x_positive),
        AxisForm(drop_equal_b=True),
        Sampler(sample_paraboloid, lambda p: {**_AROUND, "extent": 1.0}),
    ),
    FittingRules(
        (Family("hyperbolic paraboloid", "hyperbolic-paraboloid", ("a", "b"), units=_ROOTS,
                guess=guess_hyperbolic_paraboloid),),
        StandardForm(order=swap_ab(SWAP_XY_FLIP_Z), x_axis=x_positive),
        AxisForm(),
        Sampler(sample_hyperbolic_paraboloid, lambda p: {**_AROUND, "extent": 1.0}),
    ),
    FittingRules(
        (Family("circular hyperboloid of one sheet", "hyperboloid-one-sheet", ("a", "c"),
                ties={"b": "a"}, rotation_free=_AXIAL, guess=guess_hyperboloid_one,
                variant="circular"),
         Family("hyperboloid of one sheet", "hyperboloid-one-sheet", ("a", "b", "c"),
                guess=guess_hyperboloid_one, variant="elliptic")),
        StandardForm(order=swap_ab(SWAP_XY), z_axis=z_positive, x_axis=x_positive),
        AxisForm(),
        Sampler(sample_hyperboloid_one,
                lambda p: {**_AROUND, "z_range": (-2 * p["c"], 2 * p["c"])}),
    ),
    FittingRules(
        (Family("circular hyperboloid of two sheets", "hyperboloid-two-sheets", ("a", "c"),
                ties={"b": "a"}, rotation_free=_AXIAL, guess=guess_hyperboloid_two,
                variant="circular"),
         Family("hyperboloid of two sheets", "hyperboloid-two-sheets", ("a", "b", "c"),
                guess=guess_hyperboloid_two, variant="elliptic")),
        StandardForm(order=swap_ab(SWAP_XY), z_axis=z_towards_data, x_axis=x_positive),
        AxisForm(),
        Sampler(sample_hyperboloid_two,
                lambda p: {**_AROUND, "z_range": (p["c"], 3 * p["c"]), "both_sheets": False}),
    ),
    FittingRules(
        (Family("torus", "torus", ("c", "a"), rotation_free=_AXIAL, guess=guess_torus),),
        StandardForm(z_axis=z_positive, x_axis=x_towards_data),
        TorusRadii(),
        Sampler(sample_torus, lambda p: dict(_AROUND), check=tube_inside),
    ),
)

#: The entries by surface type, simplest first.
RULES: dict[str, FittingRules] = {rules.kind: rules for rules in _ENTRIES}

#: Every candidate family, simplest first within each type.
FAMILIES: tuple[Family, ...] = tuple(f for rules in _ENTRIES for f in rules.variants)


def fittable_types() -> tuple[str, ...]:
    """The surface types ``meshmap fit --type`` takes: those of :data:`meshmap.surfaces.SURFACES`
    with an entry here, in the entries' order."""
    from meshmap.surfaces import SURFACES

    return tuple(kind for kind in RULES if kind in SURFACES)


def _family_names() -> dict[str, Family]:
    """Each family by its name: its label with hyphens (``elliptic-cylinder``); where that is
    the name of its type and the type has other families, with its variant before it
    (``triaxial-ellipsoid``). Families that are their type's only one (the plane) are named by
    the type."""
    out: dict[str, Family] = {}
    for rules in _ENTRIES:
        for fam in rules.variants:
            name = "-".join(fam.label.split())
            if name == rules.kind:
                if len(rules.variants) == 1:
                    continue
                name = f"{fam.variant}-{name}"
            out[name] = fam
    return out


#: The families by name (:func:`resolve` takes these beside the surface types).
FAMILY_NAMES: dict[str, Family] = _family_names()


def fittable_families() -> tuple[str, ...]:
    """The family names ``meshmap fit --type`` takes beside the types (each fits that family
    alone), in the entries' order."""
    known = set(fittable_types())
    return tuple(name for name, fam in FAMILY_NAMES.items() if fam.kind in known)


def families_for(kind: str | None) -> tuple[Family, ...]:
    """The candidates for a requested surface type or family name (all when ``kind`` is None;
    none when it is neither: :func:`resolve` says so)."""
    known = set(fittable_types())
    if kind is None:
        return tuple(f for f in FAMILIES if f.kind in known)
    if not isinstance(kind, str):
        return ()
    name = "-".join(kind.split())  # spaces as hyphens: "elliptic cylinder"
    if name in RULES:
        return tuple(f for f in FAMILIES if f.kind == name and name in known)
    fam = FAMILY_NAMES.get(name)
    return (fam,) if fam is not None and fam.kind in known else ()


def resolve(name: str) -> tuple[str, tuple[Family, ...]]:
    """What ``meshmap fit --type NAME`` fits: the name to show, and the candidate families.

    Parameters
    ----------
    name : str
        A surface type (``cylinder``: its circular and elliptic families compete) or a family
        (``elliptic-cylinder`` or ``elliptic cylinder``: that family alone), spaces taken as
        hyphens. A type's name comes first: ``ellipsoid`` is the type, ``triaxial-ellipsoid``
        its triaxial family.

    Returns
    -------
    shown : str
        The type, or the family's label (``elliptic cylinder``), for messages.
    families : tuple of Family

    Raises
    ------
    UnknownNameError
        Neither a type nor a family; the message lists both.
    ParameterError
        A surface type with no fitting rules.

    Examples
    --------
    >>> resolve("elliptic-cylinder")[0]
    'elliptic cylinder'
    >>> [f.label for f in resolve("ellipsoid")[1]]
    ['spheroid', 'ellipsoid']
    """
    from meshmap.errors import ParameterError, UnknownNameError
    from meshmap.surfaces import SURFACES

    families = families_for(name)
    if not families:
        if isinstance(name, str) and name in SURFACES:
            raise ParameterError(f"meshmap cannot fit a {name} yet (it fits:"
                                 f" {', '.join(fittable_types())})")
        raise UnknownNameError(
            f"unknown surface type or family {name!r} (types: {', '.join(fittable_types())};"
            f" families: {', '.join(fittable_families())})")
    kind = "-".join(name.split())
    return (kind if kind in RULES else families[0].label), families
