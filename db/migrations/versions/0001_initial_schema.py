"""Initial schema: the eight tables of DESIGN §4 (db/models.py at version 0.1.0).

Revision ID: 0001
Revises:
Create Date: 2026-12-13 15:58:42.757041
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = '0001'
down_revision = None
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table('modelversion',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('kind', sa.String(length=16), nullable=False),
    sa.Column('artifact_blob', sa.String(length=64), nullable=False),
    sa.Column('config', sa.JSON(), nullable=False),
    sa.Column('metrics', sa.JSON(), nullable=False),
    sa.Column('dataset_fingerprint', sa.String(length=64), nullable=False),
    sa.Column('parent_ae_id', sa.Integer(), nullable=True),
    sa.Column('job_id', sa.Integer(), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('active', sa.Boolean(), nullable=False),
    sa.Column('activated_at', sa.DateTime(timezone=True), nullable=True),
    sa.ForeignKeyConstraint(['parent_ae_id'], ['modelversion.id'], ),
    sa.PrimaryKeyConstraint('id')
    )
    with op.batch_alter_table('modelversion', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_modelversion_active'), ['active'], unique=False)
        batch_op.create_index(batch_op.f('ix_modelversion_kind'), ['kind'], unique=False)

    op.create_table('objectinfo',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('name', sa.String(length=128), nullable=False),
    sa.Column('category', sa.String(length=16), nullable=False),
    sa.Column('mesh_ref', sa.String(length=256), nullable=False),
    sa.Column('mass', sa.Float(), nullable=True),
    sa.PrimaryKeyConstraint('id')
    )
    with op.batch_alter_table('objectinfo', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_objectinfo_category'), ['category'], unique=False)
        batch_op.create_index(batch_op.f('ix_objectinfo_name'), ['name'], unique=True)

    op.create_table('operator',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('name', sa.String(length=64), nullable=False),
    sa.Column('role', sa.String(length=16), nullable=False),
    sa.Column('token_hash', sa.String(length=64), nullable=False),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('disabled', sa.Boolean(), nullable=False),
    sa.PrimaryKeyConstraint('id')
    )
    with op.batch_alter_table('operator', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_operator_name'), ['name'], unique=True)
        batch_op.create_index(batch_op.f('ix_operator_token_hash'), ['token_hash'], unique=True)

    op.create_table('capture',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('object_id', sa.Integer(), nullable=True),
    sa.Column('operator_id', sa.Integer(), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('source', sa.String(length=16), nullable=False),
    sa.Column('depth_blob', sa.String(length=64), nullable=False),
    sa.Column('color_blob', sa.String(length=64), nullable=True),
    sa.Column('width', sa.Integer(), nullable=False),
    sa.Column('height', sa.Integer(), nullable=False),
    sa.Column('intrinsics', sa.JSON(), nullable=False),
    sa.Column('depth_scale', sa.Float(), nullable=False),
    sa.Column('T_base_camera', sa.JSON(), nullable=False),
    sa.Column('object_pose', sa.JSON(), nullable=True),
    sa.Column('scene_spec', sa.JSON(), nullable=True),
    sa.Column('seed', sa.Integer(), nullable=True),
    sa.ForeignKeyConstraint(['object_id'], ['objectinfo.id'], ),
    sa.ForeignKeyConstraint(['operator_id'], ['operator.id'], ),
    sa.PrimaryKeyConstraint('id')
    )
    with op.batch_alter_table('capture', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_capture_created_at'), ['created_at'], unique=False)
        batch_op.create_index(batch_op.f('ix_capture_object_id'), ['object_id'], unique=False)
        batch_op.create_index(batch_op.f('ix_capture_operator_id'), ['operator_id'], unique=False)

    op.create_table('trainingjob',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('kind', sa.String(length=16), nullable=False),
    sa.Column('state', sa.String(length=16), nullable=False),
    sa.Column('progress', sa.JSON(), nullable=False),
    sa.Column('message', sa.String(length=2000), nullable=False),
    sa.Column('loss_history', sa.JSON(), nullable=True),
    sa.Column('config', sa.JSON(), nullable=False),
    sa.Column('pid', sa.Integer(), nullable=True),
    sa.Column('worker_id', sa.String(length=128), nullable=True),
    sa.Column('heartbeat_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('cancel_requested', sa.Boolean(), nullable=False),
    sa.Column('result_model_id', sa.Integer(), nullable=True),
    sa.Column('operator_id', sa.Integer(), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('started_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('finished_at', sa.DateTime(timezone=True), nullable=True),
    sa.ForeignKeyConstraint(['operator_id'], ['operator.id'], ),
    sa.ForeignKeyConstraint(['result_model_id'], ['modelversion.id'], ),
    sa.PrimaryKeyConstraint('id')
    )
    with op.batch_alter_table('trainingjob', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_trainingjob_created_at'), ['created_at'], unique=False)
        batch_op.create_index(batch_op.f('ix_trainingjob_state'), ['state'], unique=False)

    op.create_table('proposal',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('capture_id', sa.Integer(), nullable=False),
    sa.Column('rank', sa.Integer(), nullable=False),
    sa.Column('score', sa.Float(), nullable=False),
    sa.Column('width', sa.Float(), nullable=False),
    sa.Column('height', sa.Float(), nullable=False),
    sa.Column('depth', sa.Float(), nullable=False),
    sa.Column('pose', sa.JSON(), nullable=False),
    sa.Column('proposer', sa.String(length=32), nullable=False),
    sa.ForeignKeyConstraint(['capture_id'], ['capture.id'], ),
    sa.PrimaryKeyConstraint('id')
    )
    with op.batch_alter_table('proposal', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_proposal_capture_id'), ['capture_id'], unique=False)

    op.create_table('grasppair',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('uid', sa.String(length=36), nullable=False),
    sa.Column('capture_id', sa.Integer(), nullable=False),
    sa.Column('proposal_id', sa.Integer(), nullable=False),
    sa.Column('rigid_pose', sa.JSON(), nullable=False),
    sa.Column('soft_pose', sa.JSON(), nullable=False),
    sa.Column('operator_id', sa.Integer(), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('deleted_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('deleted_by_id', sa.Integer(), nullable=True),
    sa.ForeignKeyConstraint(['capture_id'], ['capture.id'], ),
    sa.ForeignKeyConstraint(['deleted_by_id'], ['operator.id'], ),
    sa.ForeignKeyConstraint(['operator_id'], ['operator.id'], ),
    sa.ForeignKeyConstraint(['proposal_id'], ['proposal.id'], ),
    sa.PrimaryKeyConstraint('id')
    )
    with op.batch_alter_table('grasppair', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_grasppair_capture_id'), ['capture_id'], unique=False)
        batch_op.create_index(batch_op.f('ix_grasppair_created_at'), ['created_at'], unique=False)
        batch_op.create_index(batch_op.f('ix_grasppair_operator_id'), ['operator_id'], unique=False)
        batch_op.create_index(batch_op.f('ix_grasppair_proposal_id'), ['proposal_id'], unique=False)
        batch_op.create_index(batch_op.f('ix_grasppair_uid'), ['uid'], unique=True)
        batch_op.create_index('ix_graspppair_created_deleted', ['created_at', 'deleted_at'], unique=False)

    op.create_table('trial',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('capture_id', sa.Integer(), nullable=False),
    sa.Column('pair_id', sa.Integer(), nullable=True),
    sa.Column('pose_source', sa.String(length=16), nullable=False),
    sa.Column('gripper', sa.String(length=16), nullable=False),
    sa.Column('pose', sa.JSON(), nullable=False),
    sa.Column('model_version_id', sa.Integer(), nullable=True),
    sa.Column('outcome', sa.String(length=16), nullable=False),
    sa.Column('outcome_source', sa.String(length=16), nullable=True),
    sa.Column('suggested_outcome', sa.String(length=16), nullable=True),
    sa.Column('measurements', sa.JSON(), nullable=True),
    sa.Column('blind', sa.Boolean(), nullable=False),
    sa.Column('operator_id', sa.Integer(), nullable=True),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('labelled_at', sa.DateTime(timezone=True), nullable=True),
    sa.Column('labelled_by_id', sa.Integer(), nullable=True),
    sa.ForeignKeyConstraint(['capture_id'], ['capture.id'], ),
    sa.ForeignKeyConstraint(['labelled_by_id'], ['operator.id'], ),
    sa.ForeignKeyConstraint(['model_version_id'], ['modelversion.id'], ),
    sa.ForeignKeyConstraint(['operator_id'], ['operator.id'], ),
    sa.ForeignKeyConstraint(['pair_id'], ['grasppair.id'], ),
    sa.PrimaryKeyConstraint('id')
    )
    with op.batch_alter_table('trial', schema=None) as batch_op:
        batch_op.create_index(batch_op.f('ix_trial_capture_id'), ['capture_id'], unique=False)
        batch_op.create_index(batch_op.f('ix_trial_created_at'), ['created_at'], unique=False)
        batch_op.create_index(batch_op.f('ix_trial_operator_id'), ['operator_id'], unique=False)
        batch_op.create_index(batch_op.f('ix_trial_outcome'), ['outcome'], unique=False)
        batch_op.create_index(batch_op.f('ix_trial_pair_id'), ['pair_id'], unique=False)

    # ModelVersion.job_id ↔ TrainingJob.result_model_id form a cycle: add this FK last.
    with op.batch_alter_table('modelversion', schema=None) as batch_op:
        batch_op.create_foreign_key('fk_modelversion_job_id', 'trainingjob', ['job_id'], ['id'])



def downgrade() -> None:
    with op.batch_alter_table('modelversion', schema=None) as batch_op:
        batch_op.drop_constraint('fk_modelversion_job_id', type_='foreignkey')
    with op.batch_alter_table('trial', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_trial_pair_id'))
        batch_op.drop_index(batch_op.f('ix_trial_outcome'))
        batch_op.drop_index(batch_op.f('ix_trial_operator_id'))
        batch_op.drop_index(batch_op.f('ix_trial_created_at'))
        batch_op.drop_index(batch_op.f('ix_trial_capture_id'))

    op.drop_table('trial')
    with op.batch_alter_table('grasppair', schema=None) as batch_op:
        batch_op.drop_index('ix_graspppair_created_deleted')
        batch_op.drop_index(batch_op.f('ix_grasppair_uid'))
        batch_op.drop_index(batch_op.f('ix_grasppair_proposal_id'))
        batch_op.drop_index(batch_op.f('ix_grasppair_operator_id'))
        batch_op.drop_index(batch_op.f('ix_grasppair_created_at'))
        batch_op.drop_index(batch_op.f('ix_grasppair_capture_id'))

    op.drop_table('grasppair')
    with op.batch_alter_table('proposal', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_proposal_capture_id'))

    op.drop_table('proposal')
    with op.batch_alter_table('trainingjob', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_trainingjob_state'))
        batch_op.drop_index(batch_op.f('ix_trainingjob_created_at'))

    op.drop_table('trainingjob')
    with op.batch_alter_table('capture', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_capture_operator_id'))
        batch_op.drop_index(batch_op.f('ix_capture_object_id'))
        batch_op.drop_index(batch_op.f('ix_capture_created_at'))

    op.drop_table('capture')
    with op.batch_alter_table('operator', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_operator_token_hash'))
        batch_op.drop_index(batch_op.f('ix_operator_name'))

    op.drop_table('operator')
    with op.batch_alter_table('objectinfo', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_objectinfo_name'))
        batch_op.drop_index(batch_op.f('ix_objectinfo_category'))

    op.drop_table('objectinfo')
    with op.batch_alter_table('modelversion', schema=None) as batch_op:
        batch_op.drop_index(batch_op.f('ix_modelversion_kind'))
        batch_op.drop_index(batch_op.f('ix_modelversion_active'))

    op.drop_table('modelversion')
