"""ament_python package ftc_controller (builds with colcon; installs with pip -e)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'ftc_controller'

# Data files are globbed so that the list follows the tree: ament_python
# installs them under share/ftc_controller/ (found again by ftc_msgs_py.paths).
data_dirs = ['config', 'doc']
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
    package_data={'ftc_controller': ['parameters.yaml', 'core/gains.yaml']},
    install_requires=['setuptools', 'numpy', 'pyyaml'],
    zip_safe=True,
    maintainer='FTC maintainers',
    maintainer_email='ftc-maintainers@example.org',
    description='Finite-time constrained tracking controller (Lou, Wen, Shavetov 2025) as a pure numpy core and an rclpy node.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': ['ftc_controller = ftc_controller.node:main'],
    },
)
