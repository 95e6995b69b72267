"""
Which figures a set of runs gets, which runs each shows, and how the runs are named in them.

Each figure answers one question and shows only the runs that question needs. The runs are
chosen by how their configuration differs from the *reference*: for every setting, the value
most runs share (for ``config/paper_experiment.yaml``: the NURBS path, constant feed, the
paper's controller, the realistic plant). A question names the settings it is about; a run
belongs to it when it differs from the reference in those settings only. Legends name a run by
those differences in words ("ideal plant + friction", "five-order polynomial, stopping at every
via point"), never by its key.

Questions (file names as before, so README links stay valid):

- ``path_<path>.png``: where along the path the tool leaves it, and by how much (the paper's
  controller, constant feed, at most the ideal and the realistic plant);
- ``contour_error_<plant>.png``: NURBS against the five-order polynomials (Fig. 13), one
  figure per plant;
- ``contour_error_time_law_<plant>.png``: what the paper's time law u = t / T costs;
- ``contour_error_causes.png``: which non-ideality of the realistic plant sets the error, and
  what integral action does;
- ``contour_error_controllers.png``: the paper's controller against the baselines;
- ``contour_error_compensation.png``: what each step of friction compensation buys.
"""

from collections import Counter
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

from sr4c_contour.core.experiment.run_record import RunRecord
from sr4c_contour.core.experiment.scenario import flatten

PLANT_SWITCHES = ('plant.friction', 'plant.quantisation', 'plant.noise',
                  'plant.actuator_delay', 'plant.torque_limits')
_PATH_WORDS = {
    'nurbs': 'NURBS', 'quintic_rest_to_rest': 'five-order polynomial, stopping at every via '
    'point', 'quintic_spline': 'five-order spline through the via points', 'file': 'path file'}
_CONTROLLER_WORDS = {
    'local_frame_ccc': "paper's controller (local-frame cross-coupled)",
    'cartesian_ct': 'Cartesian computed torque', 'classic_ccc': 'classic cross-coupled',
    'joint_pd': 'joint PD + gravity compensation'}
_TIME_LAW_WORDS = {'linear': "paper's time law u = t / T",
                   'constant_feed': 'constant feed, jerk-limited start and stop'}
_SWITCH_WORDS = {'plant.friction': 'friction', 'plant.quantisation': 'encoder quantisation',
                 'plant.noise': 'measurement noise', 'plant.actuator_delay': 'actuator delay',
                 'plant.torque_limits': 'torque limits'}
_INTEGRAL = 'controller.local_frame_ccc.contour_integral_gain_per_s'
_MASS = 'controller.model_mass_scale'
_COMPENSATION = ('controller.friction_feedforward', 'controller.velocity_source',
                 'controller.disturbance_compensation', 'controller.friction_model.coulomb_nm',
                 'controller.friction_model.viscous_nm_s_per_rad')


@dataclass(frozen=True)
class PlannedFigure:
    """
    One figure to draw.

    :param kind: 'path' (Figs. 9/10) or 'contour' (contour error against time, Fig. 13).
    :param filename: PNG file name.
    :param title: the question the figure answers.
    :param records: the runs it shows.
    :param labels: legend text of each run, same order.
    :param log_scale: draw the error axis logarithmically (errors that differ by decades).
    """

    kind: str
    filename: str
    title: str
    records: tuple[RunRecord, ...]
    labels: tuple[str, ...]
    log_scale: bool = False


_RENAMED = {'controller.contour_integral_gain_per_s': _INTEGRAL}
"""Keys of records written before the controller gains got their own namespace."""


def run_settings(record: RunRecord) -> dict[str, Any]:
    """
    Return a run's configuration as flat dotted keys.

    :param record: the run (``metadata['config']`` is its nested configuration).
    :return: key -> value (lists as tuples, so values compare and count).
    """
    flat = flatten(record.metadata.get('config', {}))
    return {_RENAMED.get(k, k): tuple(v) if isinstance(v, list) else v for k, v in flat.items()}


def reference_settings(settings: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """
    Return, for every setting, the value most runs have (ties: the first run's value).

    :param settings: the flat settings of each run.
    :return: key -> the reference value.
    """
    reference = {}
    for key in {k for s in settings for k in s}:
        values = [s.get(key) for s in settings]
        counts = Counter(values)
        top = max(counts.values())
        reference[key] = next(v for v in values if counts[v] == top)
    return reference


def differences(settings: Mapping[str, Any], reference: Mapping[str, Any]) -> set[str]:
    """
    Return the keys whose value differs from the reference.

    :param settings: one run's flat settings.
    :param reference: the reference settings.
    :return: the differing keys (``metrics.*`` and ``plant.seed`` ignored: they do not change
        what the run is).
    """
    return {k for k, v in settings.items()
            if reference.get(k) != v and not k.startswith('metrics.') and k != 'plant.seed'}


def _plant_words(settings: Mapping[str, Any]) -> str:
    words = f'{settings.get("plant.preset", "?")} plant'
    for key in PLANT_SWITCHES:
        value = settings.get(key, 'preset')
        if value == 'on':
            words += f' + {_SWITCH_WORDS[key]}'
        elif value == 'off':
            words += f' without {_SWITCH_WORDS[key]}'
    return words


def _compensation_words(settings: Mapping[str, Any]) -> str:
    words = []
    if settings.get('controller.friction_feedforward'):
        words.append('friction feed-forward')
    if settings.get('controller.velocity_source') == 'observer':
        words.append('observer velocity')
    if settings.get('controller.disturbance_compensation'):
        words.append('disturbance compensation')
    coulomb = settings.get('controller.friction_model.coulomb_nm')
    if words and coulomb:
        words.append(f'model Coulomb friction {coulomb[0]:g} N m on joint 1')
    if settings.get(_MASS, 1.0) != 1.0:
        words.append(f'model masses x{settings[_MASS]:g}')
    return ', '.join(words) or "paper's controller, no compensation"


def describe(settings: Mapping[str, Any], about: Sequence[str]) -> str:
    """
    Name a run in words by the settings a figure is about.

    :param settings: the run's flat settings.
    :param about: which aspects to name, in order: 'path', 'time_law', 'plant', 'controller',
        'compensation'.
    :return: e.g. "five-order polynomial, stopping at every via point".
    """
    parts = []
    for aspect in about:
        if aspect == 'path':
            parts.append(_PATH_WORDS.get(settings.get('path.type'), str(settings.get(
                'path.type'))))
        elif aspect == 'time_law':
            parts.append(_TIME_LAW_WORDS.get(settings.get('time_law.type'), str(settings.get(
                'time_law.type'))))
        elif aspect == 'plant':
            parts.append(_plant_words(settings))
        elif aspect == 'controller':
            words = _CONTROLLER_WORDS.get(settings.get('controller.type'),
                                          str(settings.get('controller.type')))
            if settings.get(_MASS, 1.0) != 1.0:
                words += f', model masses x{settings[_MASS]:g}'
            parts.append(words)
        elif aspect == 'compensation':
            parts.append(_compensation_words(settings))
        if aspect in ('plant', 'controller') and settings.get(_INTEGRAL, 0.0) > 0.0 and \
                aspect == about[-1]:
            parts.append(f'+ integral action {settings[_INTEGRAL]:g} /s')
    return ', '.join(parts)


@dataclass(frozen=True)
class _Question:
    kind: str
    filename: str
    title: str
    allowed: frozenset
    about: tuple[str, ...]
    varies: tuple[str, ...]
    group_by: str = ''
    log_scale: bool = False
    accept: Callable[[Mapping[str, Any], Mapping[str, Any]], bool] = lambda s, r: True
    max_runs: int = 6
    min_runs: int = 2


_SAME_PATH = ('path.type',)


def _quintic_time_law(settings, reference) -> bool:
    # the rest-to-rest quintic has no arc-length law: its time law comes with the path
    return settings.get('path.type') != reference.get('path.type') or \
        settings.get('time_law.type') == reference.get('time_law.type')


def _compensation_or_nominal(settings, reference) -> bool:
    # a model error without compensation belongs to the controllers figure
    return settings.get(_MASS, 1.0) == reference.get(_MASS, 1.0) or bool(
        settings.get('controller.friction_feedforward')
        or settings.get('controller.disturbance_compensation'))


QUESTIONS = (
    _Question('path', 'path_{value}.png', 'Where does the tool leave the {words} path?',
              frozenset({'plant.preset', 'time_law.type', 'time_law.duration_s'}), ('plant',),
              (), group_by='path.type', accept=_quintic_time_law, max_runs=2, min_runs=1),
    _Question('contour', 'contour_error_{value}.png',
              'NURBS or five-order polynomials? Contour error on the {value} plant',
              frozenset({'path.type', 'time_law.type', 'time_law.duration_s'}), ('path',),
              ('path.type',), group_by='plant.preset', accept=_quintic_time_law, min_runs=1),
    _Question('contour', 'contour_error_time_law_{value}.png',
              "What the paper's time law u = t / T costs (NURBS, {value} plant)",
              frozenset({'time_law.type', 'time_law.duration_s'}), ('time_law',),
              ('time_law.type',), group_by='plant.preset', log_scale=True),
    _Question('contour', 'contour_error_causes.png',
              'What sets the contour error of the realistic plant?',
              frozenset({'plant.preset', *PLANT_SWITCHES, _INTEGRAL}), ('plant',),
              (*PLANT_SWITCHES, _INTEGRAL), log_scale=True),
    _Question('contour', 'contour_error_controllers.png',
              "The paper's controller against the baselines (NURBS, realistic plant)",
              frozenset({'controller.type', _MASS}), ('controller',),
              ('controller.type', _MASS), log_scale=True),
    _Question('contour', 'contour_error_compensation.png',
              'What friction compensation buys (NURBS, realistic plant)',
              frozenset({*_COMPENSATION, _MASS}), ('compensation',), _COMPENSATION,
              log_scale=True, accept=_compensation_or_nominal),
)


def plan_figures(records: Sequence[RunRecord]) -> list[PlannedFigure]:
    """
    Decide the comparison figures of a set of runs (see the module docstring).

    A comparison with fewer than two runs, or whose runs do not differ in what it is about,
    gets no figure; the path figure and the contour error per plant are drawn for one run too.

    :param records: the runs (their ``metadata['config']``).
    :return: the figures, in the order of :data:`QUESTIONS`.
    """
    settings = [run_settings(r) for r in records]
    reference = reference_settings(settings)
    planned = []
    for question in QUESTIONS:
        chosen = [(r, s) for r, s in zip(records, settings)
                  if differences(s, reference) <= question.allowed | {question.group_by}
                  and question.accept(s, reference)]
        groups: dict[Any, list] = {}
        for record, s in chosen:
            groups.setdefault(s.get(question.group_by) if question.group_by else '', []).append(
                (record, s))
        for value, members in groups.items():
            members = members[:question.max_runs]
            if question.kind == 'path':
                # the ideal plant first, so the realistic trace is drawn on top
                members.sort(key=lambda m: m[1].get('plant.preset') != 'ideal')
            if len(members) < question.min_runs or (len(members) > 1 and question.varies and len(
                    {tuple(s.get(k) for k in question.varies) for _, s in members}) < 2):
                continue
            words = _PATH_WORDS.get(value, str(value))
            planned.append(PlannedFigure(
                question.kind, question.filename.format(value=value),
                question.title.format(value=value, words=words),
                tuple(r for r, _ in members),
                tuple(describe(s, question.about) for _, s in members), question.log_scale))
    return planned
