"""ament_python package ftc_tools (builds with colcon; installs with pip -e)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'ftc_tools'

# Data files are globbed so that the list follows the tree: ament_python
# installs them under share/ftc_tools/ (found again by ftc_msgs_py.paths).
data_dirs = ['config']
data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
    ('share/' + package_name, ['package.xml']),
]
for d in data_dirs:
    files = [f for f in glob(d + '/*') if not f.endswith('/__pycache__')]
    if files:
        data_files.append(('share/' + package_name + '/' + d, files))

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=data_files,
    install_requires=['setuptools', 'numpy', 'pyyaml', 'matplotlib', 'mcap', 'mcap-ros2-support',
                      'zstandard', 'lz4', 'tqdm', 'foxglove-sdk'],
    zip_safe=True,
    maintainer='FTC maintainers',
    maintainer_email='ftc-maintainers@example.org',
    description='Recorder (rosbag2 MCAP), bag analysis, replay and system launcher of the FTC system.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'recorder = ftc_tools.recorder:main',
            'analyze_bag = ftc_tools.analyze_bag:main',
            'start_system = ftc_tools.launcher:main',
            'play_bag = ftc_tools.play_cli:main',
            'ftc_param = ftc_tools.param_client:main',
            'replay_controller = ftc_tools.replay:main',
            'live_view = ftc_tools.live_view:main',
            'live_layout = ftc_tools.live_layout:main',
        ],
    },
)
