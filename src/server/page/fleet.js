// The fwav fleet page: polls /api/sessions (ListSessions in proto3 JSON),
// draws a top view of every session and a row per session, and sends
// HOLD / RESUME / ABORT through /api/sessions/{id}/command (CommandSession).
// No dependencies. Every value from the server goes into the page as text
// (textContent / SVG attributes), never as markup.
'use strict';

const POLL_MS = 200;            // 5 Hz
const PATH_REFRESH_MS = 5000;   // reference paths are refetched this often
const MAX_TRAIL_POINTS = 6000;  // flown path kept per session (20 min at 5 Hz)
const SVG_NS = 'http://www.w3.org/2000/svg';
const COLORS = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e', '#17becf', '#8c564b', '#e377c2'];
const TOKEN_KEY = 'fwav-operator-token';

const state = {
  sessions: [],                 // the last ListSessions answer's records
  trails: new Map(),            // id -> [[x, y], ...] positions seen
  paths: new Map(),             // id -> {points: [[x, y, z]...], fetched: ms, mode}
  colors: new Map(),            // id -> colour
  nextColor: 0,
  token: sessionStorage.getItem(TOKEN_KEY) || '',
  polling: false,
};

const $ = (id) => document.getElementById(id);

function headers(extra) {
  const h = Object.assign({}, extra || {});
  if (state.token) h.Authorization = 'Bearer ' + state.token;
  return h;
}

// One API call; resolves to {ok, status, body} (body parsed JSON or null).
async function api(path, options) {
  const opts = Object.assign({ cache: 'no-store' }, options || {});
  opts.headers = headers(opts.headers);
  const res = await fetch(path, opts);
  let body = null;
  try { body = await res.json(); } catch (_) { body = null; }
  if (res.status === 401 || res.status === 403) askForToken(body);
  return { ok: res.ok, status: res.status, body };
}

function askForToken(body) {
  const form = $('token-form');
  form.hidden = false;
  let said = body && body.message ? body.message : '';
  if (body && body.metadata && body.metadata.scope) said += ' (it needs the ' + body.metadata.scope + ' scope)';
  $('token-error').textContent = said;
}

$('token-form').addEventListener('submit', (e) => {
  e.preventDefault();
  state.token = $('token').value.trim();
  sessionStorage.setItem(TOKEN_KEY, state.token);
  $('token-form').hidden = true;
  poll();
});

const num = (v) => (v === undefined || v === null ? 0 : Number(v));
const modeName = (m) => (m || 'CONTROL_MODE_UNSPECIFIED').replace(/^CONTROL_MODE_/, '');
const fixed = (v, d) => num(v).toFixed(d);

function colorOf(id) {
  if (!state.colors.has(id)) {
    state.colors.set(id, COLORS[state.nextColor % COLORS.length]);
    state.nextColor += 1;
  }
  return state.colors.get(id);
}

async function poll() {
  if (state.polling) return;
  state.polling = true;
  try {
    const r = await api('api/sessions');
    if (!r.ok) {
      $('summary').textContent = r.body && r.body.message ? r.body.code + ': ' + r.body.message : 'HTTP ' + r.status;
      return;
    }
    $('token-form').hidden = true;
    update(r.body || {});
  } catch (e) {
    $('summary').textContent = 'server unreachable (' + e.message + ')';
  } finally {
    state.polling = false;
  }
}

function update(list) {
  const sessions = list.sessions || [];
  state.sessions = sessions;
  const open = new Set(sessions.map((s) => s.session_id));
  for (const id of [...state.trails.keys()]) if (!open.has(id)) state.trails.delete(id);
  for (const id of [...state.paths.keys()]) if (!open.has(id)) state.paths.delete(id);
  const now = Date.now();
  for (const s of sessions) {
    const id = s.session_id;
    if (s.position_m) {
      const p = [num(s.position_m.x), num(s.position_m.y)];
      const trail = state.trails.get(id) || [];
      const last = trail[trail.length - 1];
      if (!last || Math.hypot(p[0] - last[0], p[1] - last[1]) > 1e-3) trail.push(p);
      if (trail.length > MAX_TRAIL_POINTS) trail.splice(0, trail.length - MAX_TRAIL_POINTS);
      state.trails.set(id, trail);
    }
    const path = state.paths.get(id);
    if (!path || path.mode !== s.mode || now - path.fetched > PATH_REFRESH_MS) {
      fetchPath(id, s.mode);
    }
  }
  const modes = {};
  for (const s of sessions) modes[modeName(s.mode)] = (modes[modeName(s.mode)] || 0) + 1;
  const parts = Object.keys(modes).sort().map((m) => modes[m] + ' ' + m);
  $('summary').textContent = sessions.length + (sessions.length === 1 ? ' session' : ' sessions') +
    (parts.length ? ': ' + parts.join(', ') : '');
  const t = list.server_unix_time_s ? new Date(num(list.server_unix_time_s) * 1000) : new Date();
  $('updated').textContent = 'server time ' + t.toISOString().slice(11, 19) + ' UTC';
  renderTable(sessions);
  renderMap(sessions);
}

async function fetchPath(id, mode) {
  const entry = state.paths.get(id) || { points: [] };
  entry.fetched = Date.now();
  entry.mode = mode;
  state.paths.set(id, entry);
  try {
    const r = await api('api/sessions/' + encodeURIComponent(id) + '/path');
    // A path is drawn once the session has tracked: before that the
    // server does not know where the trajectory is placed (origin_m null).
    if (r.ok && r.body && state.paths.get(id) === entry) entry.points = r.body.origin_m ? r.body.points_m || [] : [];
  } catch (_) { /* the next refresh retries */ }
}

// ---- table ---------------------------------------------------------------

function cell(row, cls) {
  const td = document.createElement('td');
  if (cls) td.className = cls;
  row.appendChild(td);
  return td;
}

function newRow(id) {
  const row = document.createElement('tr');
  row.dataset.sessionId = id;
  const idCell = cell(row, 'id');
  const sw = document.createElement('span');
  sw.className = 'swatch';
  sw.style.background = colorOf(id);
  idCell.appendChild(sw);
  idCell.appendChild(document.createTextNode(id));
  for (const c of ['label', 'mode', 'time num', 'along num', 'cross num', 'alt num', 'failsafes', 'commands num']) cell(row, c);
  const ops = cell(row, 'operator');
  for (const action of ['HOLD', 'RESUME', 'ABORT']) {
    const b = document.createElement('button');
    b.type = 'button';
    b.dataset.action = action;
    b.textContent = action;
    b.addEventListener('click', () => command(id, action));
    ops.appendChild(b);
  }
  return row;
}

function renderTable(sessions) {
  const body = document.querySelector('#sessions tbody');
  $('no-sessions').hidden = sessions.length > 0;
  const rows = new Map();
  for (const r of body.querySelectorAll('tr[data-session-id]')) rows.set(r.dataset.sessionId, r);
  for (const s of sessions) {
    let row = rows.get(s.session_id);
    if (!row) {
      row = newRow(s.session_id);
      body.appendChild(row);
    }
    rows.delete(s.session_id);
    const q = (c) => row.querySelector('td.' + c);
    const label = q('label');
    label.textContent = s.session_label || '';
    const owner = document.createElement('span');
    owner.className = 'owner';
    owner.textContent = s.owner || '';
    label.appendChild(owner);
    const mode = modeName(s.mode);
    q('mode').textContent = mode;
    q('mode').className = 'mode mode-' + mode;
    q('time').textContent = fixed(s.trajectory_time_s, 1) + ' / ' + fixed(s.trajectory_duration_s, 1);
    q('along').textContent = fixed(s.along_track_error_m, 3);
    q('cross').textContent = fixed(s.cross_track_error_m, 3);
    q('alt').textContent = fixed(s.altitude_error_m, 3);
    const fs = q('failsafes');
    fs.textContent = String(num(s.failsafe_count));
    if (s.last_failsafe_reason) {
      const reason = document.createElement('span');
      reason.className = 'reason';
      reason.textContent = s.last_failsafe_reason;
      fs.appendChild(reason);
    }
    q('commands').textContent = String(num(s.commands_sent));
  }
  for (const gone of rows.values()) gone.remove();
}

async function command(id, action) {
  if (action === 'ABORT' && !window.confirm('Abort session ' + id + '? The vehicle gets failsafe commands until its station ends the session.')) return;
  const msg = $('message');
  msg.className = '';
  msg.textContent = id + ': sending ' + action + '…';
  try {
    const r = await api('api/sessions/' + encodeURIComponent(id) + '/command', {
      method: 'POST',
      headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ action: 'OPERATOR_ACTION_' + action, reason: 'from the fleet page' }),
    });
    if (r.ok) {
      const st = (r.body.status || '').replace(/^COMMAND_SESSION_STATUS_/, '');
      msg.className = st === 'ACCEPTED' ? '' : 'error';
      msg.textContent = id + ': ' + action + ' ' + st.toLowerCase() + (r.body.reason ? ': ' + r.body.reason : '');
    } else {
      msg.className = 'error';
      msg.textContent = id + ': ' + action + ' failed: ' + (r.body ? r.body.code + ': ' + r.body.message : 'HTTP ' + r.status);
    }
  } catch (e) {
    msg.className = 'error';
    msg.textContent = id + ': ' + action + ' failed: ' + e.message;
  }
  poll();
}

// ---- map -----------------------------------------------------------------

function svg(name, attrs, parent) {
  const el = document.createElementNS(SVG_NS, name);
  for (const k of Object.keys(attrs)) el.setAttribute(k, attrs[k]);
  if (parent) parent.appendChild(el);
  return el;
}

function niceStep(span) {
  const raw = span / 8;
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
  return 10 * p;
}

function renderMap(sessions) {
  const map = $('map');
  const W = 800, H = 520, PAD = 28;
  let xmin = Infinity, xmax = -Infinity, ymin = Infinity, ymax = -Infinity;
  const grow = (x, y) => {
    if (!Number.isFinite(x) || !Number.isFinite(y)) return;
    xmin = Math.min(xmin, x); xmax = Math.max(xmax, x);
    ymin = Math.min(ymin, y); ymax = Math.max(ymax, y);
  };
  for (const s of sessions) {
    const path = state.paths.get(s.session_id);
    if (path) for (const p of path.points) grow(p[0], p[1]);
    for (const p of state.trails.get(s.session_id) || []) grow(p[0], p[1]);
  }
  if (!Number.isFinite(xmin)) { xmin = -1; xmax = 1; ymin = -1; ymax = 1; }
  const margin = 0.5;
  xmin -= margin; xmax += margin; ymin -= margin; ymax += margin;
  const scale = Math.min((W - 2 * PAD) / (xmax - xmin), (H - 2 * PAD) / (ymax - ymin));
  const cx = (xmin + xmax) / 2, cy = (ymin + ymax) / 2;
  const X = (x) => W / 2 + (x - cx) * scale;
  const Y = (y) => H / 2 - (y - cy) * scale;
  const vx0 = cx - (W / 2) / scale, vx1 = cx + (W / 2) / scale;
  const vy0 = cy - (H / 2) / scale, vy1 = cy + (H / 2) / scale;

  while (map.firstChild) map.removeChild(map.firstChild);
  const grid = svg('g', {}, map);
  const step = niceStep(Math.max(vx1 - vx0, vy1 - vy0));
  const digits = step < 1 ? 1 : 0;
  for (let x = Math.ceil(vx0 / step) * step; x <= vx1; x += step) {
    svg('line', { class: 'grid', x1: X(x), x2: X(x), y1: 0, y2: H }, grid);
    svg('text', { class: 'axis-label', x: X(x) + 2, y: H - 4 }, grid).textContent = x.toFixed(digits);
  }
  for (let y = Math.ceil(vy0 / step) * step; y <= vy1; y += step) {
    svg('line', { class: 'grid', x1: 0, x2: W, y1: Y(y), y2: Y(y) }, grid);
    svg('text', { class: 'axis-label', x: 3, y: Y(y) - 3 }, grid).textContent = y.toFixed(digits);
  }
  const line = (pts) => pts.map((p, i) => (i ? 'L' : 'M') + X(p[0]).toFixed(1) + ' ' + Y(p[1]).toFixed(1)).join('');
  for (const s of sessions) {
    const id = s.session_id;
    const color = colorOf(id);
    const g = svg('g', { 'data-session-id': id }, map);
    const path = state.paths.get(id);
    if (path && path.points.length > 1) svg('path', { class: 'reference', d: line(path.points), stroke: color }, g);
    const trail = state.trails.get(id) || [];
    if (trail.length > 1) svg('path', { class: 'flown', d: line(trail), stroke: color }, g);
    if (s.position_m) {
      const x = X(num(s.position_m.x)), y = Y(num(s.position_m.y));
      if (s.heading_rad !== undefined) {
        const psi = num(s.heading_rad);
        svg('line', { class: 'heading', x1: x, y1: y, x2: x + 20 * Math.cos(psi), y2: y - 20 * Math.sin(psi), stroke: color, 'stroke-width': 3, 'stroke-linecap': 'round' }, g);
      }
      svg('circle', { class: 'vehicle', cx: x, cy: y, r: 6, fill: color, stroke: '#fff', 'stroke-width': 1.5 }, g);
      const right = x > W - 220;
      svg('text', { class: 'vehicle-label', x: right ? x - 9 : x + 9, y: y - 8, fill: color, 'text-anchor': right ? 'end' : 'start' }, g).textContent =
        (s.session_label || id) + ' · ' + modeName(s.mode);
    }
  }
}

poll();
setInterval(poll, POLL_MS);
