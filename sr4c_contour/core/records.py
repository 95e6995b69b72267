"""
Frozen records built at every control step, at the cost of one dictionary update.

A frozen dataclass's ``__init__`` sets each field through ``object.__setattr__``, about a
quarter of a microsecond apiece. A control step builds several records (the local frame, the
reference, the output and its torque terms: some 30 fields); :func:`frozen_record` fills an
instance's ``__dict__`` in one call instead, for records that have nothing to check or derive
in ``__post_init__`` (or whose caller did that already).
"""

__all__ = ['frozen_record']


def frozen_record(cls: type, **fields: object) -> object:
    """
    Build a frozen dataclass from all its fields, without its per-field ``__init__``.

    The instance is as frozen as one from the constructor (assigning a field raises
    ``FrozenInstanceError``) and equal to it field by field; ``__post_init__`` is not run.

    :param cls: the dataclass (frozen, without slots).
    :param fields: every field, by name, ``init=False`` ones included.
    :return: the instance.
    :raises TypeError: when the names are not exactly the fields of ``cls``.
    """
    if fields.keys() != cls.__dataclass_fields__.keys():
        raise TypeError(f'{cls.__name__} needs the fields {list(cls.__dataclass_fields__)}, '
                        f'got {list(fields)}')
    record = object.__new__(cls)
    record.__dict__.update(fields)
    return record
