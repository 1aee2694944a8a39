from glob import glob

from setuptools import find_packages, setup

package_name = 'hb_experiments'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='hbrig maintainers',
    maintainer_email='maintainers@hbrig.invalid',
    description='Experiments on the rig: bag recorder, step-load experiment runner, bag analysis and plots.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bag_recorder = hb_experiments.bag_recorder_node:main',
            'step_load_experiment = hb_experiments.step_load:main',
            'compare_controllers = hb_experiments.comparison:main',
            'paper_claims_report = hb_experiments.paper_claims:main',
            'bag_recover = hb_experiments.bag_recovery:main',
            'valve_excitation = hb_experiments.excitation_node:main',
            'identify_valve = hb_experiments.identify:main',
            'valve_identification_experiment = hb_experiments.valve_id_experiment:main',
            'bag_replay = hb_experiments.replay_node:main',
            'controller_replay = hb_experiments.controller_replay:main',
            'export_load = hb_experiments.load_table:main',
            'report = hb_experiments.report:main',
            'robustness = hb_experiments.robustness:main',
        ],
    },
)
