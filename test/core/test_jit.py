"""The kernels' cache: one directory per state of the core's sources, never a stale one."""

import json
import os
import subprocess
import sys

from sr4c_contour.core import jit


def test_source_stamp_follows_every_byte_and_name_of_the_sources(tmp_path):
    """The stamp changes with a file's content, its name and a new file; not otherwise."""
    package = tmp_path / 'core'
    (package / 'geometry').mkdir(parents=True)
    (package / 'kernels.py').write_text('def f(x):\n    return x + 1.0\n')
    (package / 'geometry' / 'curve.py').write_text('A = 1\n')
    (package / 'notes.txt').write_text('not a source')
    first = jit.source_stamp(package)
    assert jit.source_stamp(package) == first
    (package / 'notes.txt').write_text('still not a source')
    assert jit.source_stamp(package) == first
    (package / 'kernels.py').write_text('def f(x):\n    return x + 2.0\n')
    edited = jit.source_stamp(package)
    assert edited != first
    (package / 'geometry' / 'curve.py').rename(package / 'geometry' / 'path.py')
    renamed = jit.source_stamp(package)
    assert renamed != edited
    (package / 'extra.py').write_text('')
    assert jit.source_stamp(package) not in (first, edited, renamed)


def _cache_dir_in_subprocess(env: dict) -> dict:
    code = ('import json, numba; from sr4c_contour.core import jit; '
            'print(json.dumps([jit.CACHE_DIR, numba.config.CACHE_DIR, jit.source_stamp()]))')
    done = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                          text=True, timeout=120, check=True)
    cache_dir, numba_dir, stamp = json.loads(done.stdout.strip().splitlines()[-1])
    return {'jit': cache_dir, 'numba': numba_dir, 'stamp': stamp}


def test_kernels_are_cached_per_state_of_the_sources(tmp_path):
    """Kernels are cached in XDG_CACHE_HOME/sr4c_contour/numba-<stamp>; NUMBA_CACHE_DIR wins."""
    env = {k: v for k, v in os.environ.items() if k != 'NUMBA_CACHE_DIR'}
    env['XDG_CACHE_HOME'] = str(tmp_path / 'cache')
    seen = _cache_dir_in_subprocess(env)
    expected = tmp_path / 'cache' / 'sr4c_contour' / f'numba-{seen["stamp"]}'
    assert seen['jit'] == seen['numba'] == str(expected)
    assert expected.is_dir()

    mine = tmp_path / 'mine'
    seen = _cache_dir_in_subprocess({**env, 'NUMBA_CACHE_DIR': str(mine)})
    assert seen['jit'] is None and seen['numba'] == str(mine)


def test_an_unwritable_cache_home_leaves_numba_its_own_choice(tmp_path):
    """Where the directory cannot be made, numba keeps its default (no error, no CACHE_DIR)."""
    blocker = tmp_path / 'file'
    blocker.write_text('a file where the cache home should be a directory')
    env = {k: v for k, v in os.environ.items() if k != 'NUMBA_CACHE_DIR'}
    env['XDG_CACHE_HOME'] = str(blocker)
    seen = _cache_dir_in_subprocess(env)
    assert seen['jit'] is None and seen['numba'] in ('', None)
