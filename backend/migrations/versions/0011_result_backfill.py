"""job results: the fields results gained after they were stored, back-filled where the rest of the
result gives the value (so the result models declare them as always present)

Recorded motions (``hip_inverse_dynamics``): ``reactions`` (``engine.inverse.reactions``; no seat-off
was reported, so no chair estimate), ``hip_load_check`` and ``hip_load_limitation`` from the
summary's peak, the static optimisation's balance and strengths (before they were reported the
engine had one of each: the hip's moments, eq. 3.14, and generic strengths), and, for measured
plates (which had no seat handling then), ``seat_off_s`` = [] with ``phase`` null; an estimate's
seat-offs were not stored, so they stay null.

Predicted motions (``predictive_simulation``): ``series_until_s``, ``simulated_until_s`` (a series
stored before the movement was cut ran to the horizon), ``movement_end_s`` (the first node at or
after ``settling_time_s``, ``Solution.movement_end_s``), ``start_hip_flexion_deg``, the start and
end pelvic tilts (ankle − knee + hip, ``engine.predictive.pelvis.pelvis_tilt_deg``),
``hip_muscle_count`` (the activations that are hip muscles, ``engine.muscles``), the hip load check
and its sentences (``engine.predictive.plausibility``).

Knee results: each frame's ``band`` and ``in_movement`` (before the movement window every frame was
used), ``solver_converged``, ``undefined_frames``, ``band_frames``, ``movement_window_s`` (null),
``implant_geometry`` (the default geometry: uploads did not exist); a placement's
``fixed_load_cost_after`` (before re-co-simulation ``cost_after`` was that cost),
``indices_defined`` (no undefined index among the converged movement frames after),
``index_cost_before`` / ``_after`` (the regulariser then was ‖X‖² with λ = 1 and the search started
at the reference: the costs less ‖X‖², to the 1e-6 rounding of the stored displacement),
``at_bounds`` (the degrees of freedom whose displacement equals the job's bound, the engine's test),
and, when it converged, ``status`` ("converged") and ``trial_solves_converged`` (true: converging
then required every trial solve to).

The engine modules are imported only when a row needs them (they load numpy, scipy, casadi).

Revision ID: 0011
Revises: 0010
"""
import sqlalchemy as sa
from alembic import op

revision = '0011'
down_revision = '0010'
branch_labels = None
depends_on = None

KNEE_KINDS = ('knee_evaluation', 'knee_sensitivity', 'knee_placement')
#: the indices of the knee results stored then (a migration describes the past: not read from the engine)
INDEX_NAMES = ('I_LD', 'I_LB', 'alpha_VV_deg')


def upgrade() -> None:
    bind = op.get_bind()
    jobs = sa.table('jobs', sa.column('id', sa.Uuid()), sa.column('kind', sa.String()),
                    sa.column('parameters', sa.JSON()), sa.column('result', sa.JSON()))
    query = sa.select(jobs.c.id, jobs.c.kind, jobs.c.parameters, jobs.c.result).where(
        jobs.c.kind.in_(('hip_inverse_dynamics', 'predictive_simulation') + KNEE_KINDS), jobs.c.result.is_not(None))
    for row in bind.execute(query).mappings().all():
        result = backfilled(row['kind'], row['result'], row['parameters'] or {})
        if result is not None:
            bind.execute(jobs.update().where(jobs.c.id == row['id']).values(result=result))


def downgrade() -> None:
    pass  # the added fields are what the code would have written: nothing to take back


def backfilled(kind: str, result: dict, parameters: dict) -> dict | None:
    """``result`` with its missing fields filled in, or None when it lacks none."""
    if not isinstance(result, dict):
        return None
    new = dict(result)
    if kind == 'hip_inverse_dynamics':
        _recorded(new)
    elif kind == 'predictive_simulation':
        _predicted(new)
    else:
        _knee(kind, new, parameters)
    return None if new == result else new


def _recorded(r: dict) -> None:
    summary = r.get('summary')
    if not isinstance(summary, dict) or 'peak_hip_force_bw' not in summary:
        return
    r.setdefault('static_optimisation_balance', 'hip')
    r.setdefault('static_optimisation_strengths', 'generic')
    if 'seat_off_s' not in summary:
        seat_off = [] if r.get('grf_source') == 'measured' else None
        summary = r['summary'] = dict(summary)
        summary['seat_off_s'] = seat_off
        summary['peak_after_seat_off_bw'] = seat_off
        r.setdefault('seat_off_s', seat_off)
        r.setdefault('phase', None)
    if not {'reactions', 'hip_load_check', 'hip_load_limitation'} <= set(r):
        from engine.inverse.reactions import reactions_statement
        from engine.predictive.plausibility import HipLoadCheck

        check = HipLoadCheck(summary['peak_hip_force_bw'])
        r.setdefault('reactions', reactions_statement(r['grf_source'], chair_estimated=r['grf_source'] == 'measured'
                                                      and bool(summary['seat_off_s'])))
        r.setdefault('hip_load_check', check.to_json())
        r.setdefault('hip_load_limitation', check.limitation('motion', recorded=True))


def _predicted(r: dict) -> None:
    series = r.get('series') or {}
    time_s, angles = series.get('time_s'), series.get('joint_angles_deg') or {}
    if not time_s or not {'ankle', 'knee', 'hip'} <= set(angles):
        return
    r.setdefault('series_until_s', time_s[-1])
    r.setdefault('simulated_until_s', time_s[-1])
    if 'movement_end_s' not in r and 'settling_time_s' in r:
        k = next((i for i, t in enumerate(time_s) if t >= r['settling_time_s'] - 1e-9), len(time_s))
        r['movement_end_s'] = time_s[min(len(time_s), k + 1) - 1]
    r.setdefault('start_hip_flexion_deg', angles['hip'][0])
    if 'hip_muscle_count' not in r and isinstance(series.get('activations'), dict):
        from engine.muscles import MUSCLE_NAMES

        r['hip_muscle_count'] = sum(name in MUSCLE_NAMES for name in series['activations'])

    def tilt(i: int) -> float:
        return angles['ankle'][i] - angles['knee'][i] + angles['hip'][i]

    r.setdefault('start_pelvic_tilt_deg', tilt(0))
    r.setdefault('end_pelvic_tilt_deg', tilt(-1))
    if not {'hip_load_check', 'hip_load_limitation', 'motion_comparison'} <= set(r):
        from engine.predictive.plausibility import HipLoadCheck, hip_load_limitation, motion_comparison

        peak = r['peak_hip_contact_force_bw']
        r.setdefault('hip_load_check', HipLoadCheck(peak).to_json())
        r.setdefault('hip_load_limitation', hip_load_limitation(r['activity'], peak))
        r.setdefault('motion_comparison', motion_comparison(r['activity']))


def _knee(kind: str, r: dict, parameters: dict) -> None:
    if 'implant_geometry' not in r and 'implant' in r:
        r['implant_geometry'] = {'knee_implant_id': parameters.get('knee_implant_id'), 'geometry_source': 'default',
                                 'geometry_name': r['implant'], 'files_sha256': None}
    for key in ('frames', 'frames_before', 'frames_after'):
        if isinstance(r.get(key), list):
            r[key] = [_frame(f) for f in r[key]]
    if kind == 'knee_evaluation' and isinstance(r.get('frames'), list):
        frames = r['frames']
        used = [k for k, f in enumerate(frames) if f['converged'] and f['in_movement']]
        r.setdefault('solver_converged', all(f['converged'] for f in frames if f['in_movement']))
        r.setdefault('undefined_frames', {n: [k for k in used if frames[k][n] is None] for n in ('I_LD', 'I_LB')})
        r.setdefault('movement_window_s', None)
        if 'band_frames' not in r:
            r['band_frames'] = {}
            for band in ('low', 'mid', 'high'):
                mine = [k for k in used if frames[k]['band'] == band]
                r['band_frames'][band] = {'n_frames': len(mine),
                                          'undefined': {n: sum(frames[k][n] is None for k in mine)
                                                        for n in INDEX_NAMES}}
    if kind == 'knee_placement':
        _placement(r)


def _placement(r: dict) -> None:
    if 'fixed_load_cost_after' not in r and 'cost_after' in r:
        r['fixed_load_cost_after'] = r['cost_after']
    if 'index_cost_before' not in r and {'cost_before', 'cost_after', 'displacement'} <= set(r):
        # the regulariser then was ‖X‖² (mm and deg alike, λ = 1) and the search started at the reference
        r['index_cost_before'] = r['cost_before']
        r['index_cost_after'] = r['cost_after'] - sum(v * v for dofs in r['displacement'].values()
                                                      for v in dofs.values())
    if r.get('converged') is True:  # what the engine writes for a converged optimisation
        r.setdefault('status', 'converged')
        r.setdefault('trial_solves_converged', True)  # then part of converged
    if 'indices_defined' not in r and isinstance(r.get('frames_after'), list):
        r['indices_defined'] = not any(f['converged'] and f['in_movement'] and (f['I_LD'] is None or f['I_LB'] is None)
                                       for f in r['frames_after'])
    if 'at_bounds' not in r and isinstance(r.get('displacement'), dict) and 'bounds_mm' in r:
        from engine.knee.placement import ROTATION_DOFS, VECTOR_LAYOUT

        r['at_bounds'] = []
        for component, dof in VECTOR_LAYOUT:
            value = r['displacement'].get(component, {}).get(dof)
            bound = r['bounds_deg'] if dof in ROTATION_DOFS else r['bounds_mm']
            if value is not None and abs(abs(value) - bound) < 1e-6:
                r['at_bounds'].append({'component': component, 'dof': dof, 'value': float(value)})


def _frame(frame: dict) -> dict:
    if 'band' in frame and 'in_movement' in frame:
        return frame
    from engine.knee.constants import BAND_EDGES_DEG

    low, high = BAND_EDGES_DEG
    flexion = frame['knee_flexion_deg']
    band = 'low' if flexion < low else 'high' if flexion > high else 'mid'
    return {'band': band, 'in_movement': True} | frame
