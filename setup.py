"""Install the sr4c_contour ament_python package."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'sr4c_contour'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[PACKAGE, PACKAGE + '.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.urdf') + glob('config/*.yaml')),
        ('share/' + PACKAGE + '/config', glob('config/*.rviz') + glob('config/*.nc')
         + glob('config/*.csv')),
        ('share/' + PACKAGE + '/config/sweeps', glob('config/sweeps/*.yaml')),
        ('share/' + PACKAGE + '/scripts', glob('scripts/*.sh')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='sr4c_contour maintainers',
    maintainer_email='sr4c-contour@example.com',
    description='NURBS contouring control of the SR4C arm in the local task frame.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'trajectory = sr4c_contour.nodes.trajectory:main',
            'robot_sim = sr4c_contour.nodes.robot_sim:main',
            'controller = sr4c_contour.nodes.controller:main',
            'error_logger = sr4c_contour.nodes.error_logger:main',
            'analyze = sr4c_contour.analysis.cli:main',
            'reindex = sr4c_contour.analysis.reindex:main',
            'experiment = sr4c_contour.analysis.experiment_cli:main',
            'graph = sr4c_contour.supervisor.cli:main',
            'identify_friction = sr4c_contour.analysis.identify_cli:main',
            'generate_urdf = sr4c_contour.core.robot.urdf:main',
            'trace_markers = sr4c_contour.nodes.trace_markers:main',
        ],
    },
)
