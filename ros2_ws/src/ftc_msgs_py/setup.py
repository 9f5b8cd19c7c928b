"""ament_python package ftc_msgs_py (builds with colcon; installs with pip -e)."""

from glob import glob

from setuptools import find_packages, setup

package_name = 'ftc_msgs_py'

# Data files are globbed so that the list follows the tree: ament_python
# installs them under share/ftc_msgs_py/ (found again by ftc_msgs_py.paths).
data_dirs = []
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
    # the Fast DDS defaults ftc_msgs_py.dds points every process at
    package_data={package_name: ['fastdds_profiles.xml']},
    data_files=data_files,
    install_requires=['setuptools', 'numpy'],
    zip_safe=False,  # fastdds_profiles.xml is read by path
    maintainer='FTC maintainers',
    maintainer_email='ftc-maintainers@example.org',
    description='Topic names, joints, QoS and message layouts of the FTC system, with numpy conversions.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [],
    },
)
