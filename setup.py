"""ament_python package definition for swerve_icr_ros."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'swerve_icr_ros'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer="swerve_icr_ros maintainers (contact: the project's issue tracker)",
    maintainer_email='maintainers@users.noreply.swerveicrros.example',
    description='ICR master-slave swerve controller with SPARK MAX CAN hardware interface.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            f'controller = {PACKAGE}.nodes.controller_node:main',
            f'sim_hardware = {PACKAGE}.nodes.sim_hardware_node:main',
            f'hardware = {PACKAGE}.nodes.hardware_node:main',
            f'send_goal = {PACKAGE}.nodes.send_goal:main',
            f'send_path = {PACKAGE}.nodes.send_path:main',
            f'survey = {PACKAGE}.analysis.survey_run:main',
            f'demo = {PACKAGE}.analysis.demo:main',
            f'paper_reproduction = {PACKAGE}.analysis.paper_reproduction:main',
            f'spark_emulator = {PACKAGE}.spark.emulator_main:main',
        ],
    },
)
