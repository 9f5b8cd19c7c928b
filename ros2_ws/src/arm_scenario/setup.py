"""ament_python package arm_scenario (builds with colcon; installs with pip -e)."""

from setuptools import find_packages, setup

package_name = 'arm_scenario'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # the paper's scenario (Section 4 of Lou, Wen, Shavetov 2025), read by every tool
    package_data={package_name: ['scenarios/*.yaml', 'schemas/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'numpy', 'pyyaml', 'pin'],
    zip_safe=False,  # the scenario files are read by path
    maintainer='FTC maintainers',
    maintainer_email='ftc-maintainers@example.org',
    description='The arm and its experiment: model, URDF, time signals, scenario loader and metrics (pure numpy).',
    license='Apache-2.0',
    tests_require=['pytest'],
)
