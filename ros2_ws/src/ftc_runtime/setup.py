"""ament_python package ftc_runtime (builds with colcon; installs with pip -e)."""

from setuptools import find_packages, setup

package_name = 'ftc_runtime'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools', 'pyyaml'],
    zip_safe=True,
    maintainer='FTC maintainers',
    maintainer_email='ftc-maintainers@example.org',
    description='Parameter engine, node runner and child-process helper shared by the FTC nodes and tools.',
    license='Apache-2.0',
    tests_require=['pytest'],
)
