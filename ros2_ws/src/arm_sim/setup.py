"""ament_python package arm_sim (builds with colcon; installs with pip -e)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'arm_sim'

# Data files are globbed so that the list follows the tree: ament_python
# installs them under share/arm_sim/ (found again by ftc_msgs_py.paths).
data_dirs = ['config', 'urdf', 'doc']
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
    package_data={'arm_sim': ['parameters.yaml']},
    install_requires=['setuptools', 'numpy', 'pybullet', 'psutil'],
    zip_safe=True,
    maintainer='FTC maintainers',
    maintainer_email='ftc-maintainers@example.org',
    description='pybullet two-link arm standing in for a ros2_control robot (JointState out, effort commands in).',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': ['arm_sim = arm_sim.node:main', 'robot_file = arm_sim.robot_file:main'],
    },
)
