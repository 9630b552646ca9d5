// The fleet page in a real browser: headless Chromium loads the admin
// listener's page while `fwav fleet-demo` flies simulated vehicles, and this
// checks the rendered rows against /api/sessions, the map's vehicles and
// reference paths, takes a screenshot, and presses HOLD on a tracking
// session until its row (and the server) say HOLDING.
//
// Environment (set by run.sh):
//   FLEET_URL        the page, e.g. http://127.0.0.1:9090/
//   CHROMIUM         the browser executable
//   EXPECT_VEHICLES  how many rows must appear
//   SCREENSHOT       where to write the PNG (optional)
//   OPERATOR_TOKEN   with tokens: the operator's secret (the page must ask for it)
//   WRONG_TOKEN      with tokens: a secret without the operator scope (refused first)
import puppeteer from 'puppeteer-core';

const url = process.env.FLEET_URL;
const expected = Number(process.env.EXPECT_VEHICLES || '1');
const operatorToken = process.env.OPERATOR_TOKEN || '';
const wrongToken = process.env.WRONG_TOKEN || '';
const WAIT_MS = 60000;

let failures = 0;
function check(ok, what) {
  console.log((ok ? 'ok   ' : 'FAIL ') + what);
  if (!ok) failures += 1;
}

async function api(path) {
  const headers = operatorToken ? { Authorization: 'Bearer ' + operatorToken } : {};
  const res = await fetch(new URL(path, url), { headers });
  return { status: res.status, body: await res.json() };
}

const rowsOf = (page) => page.$$eval('#sessions tbody tr[data-session-id]', (rows) => rows.map((r) => {
  const t = (c) => r.querySelector('td.' + c).textContent;
  return {
    id: r.dataset.sessionId, label: r.querySelector('td.label').firstChild?.textContent || '',
    owner: r.querySelector('td.label .owner')?.textContent || '', mode: t('mode'),
    time: t('time'), along: t('along'), cross: t('cross'), alt: t('alt'),
    failsafes: t('failsafes'), commands: t('commands'),
    buttons: [...r.querySelectorAll('button')].map((b) => b.dataset.action),
  };
}));

const browser = await puppeteer.launch({
  executablePath: process.env.CHROMIUM,
  headless: true,
  args: ['--no-sandbox', '--disable-gpu', '--disable-dev-shm-usage', '--window-size=1600,1000'],
  defaultViewport: { width: 1600, height: 1000 },
});
try {
  const page = await browser.newPage();
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  // Failed loads are judged by their response below (a session may end
  // between a poll and its path's fetch: that 404 is expected).
  page.on('console', (m) => {
    if (m.type() === 'error' && !/^Failed to load resource/.test(m.text())) errors.push(m.text());
  });
  let refusalsExpected = Boolean(operatorToken);
  page.on('response', (r) => {
    const u = new URL(r.url());
    if (r.status() < 400) return;
    if (r.status() === 404 && /^\/api\/sessions\/[^/]+\/path$/.test(u.pathname)) return;
    if (refusalsExpected && (r.status() === 401 || r.status() === 403)) return;
    errors.push(`${r.status()} for ${u.pathname}`);
  });
  page.on('dialog', (d) => d.accept());
  await page.goto(url, { waitUntil: 'load' });

  if (operatorToken) {
    await page.waitForSelector('#token-form:not([hidden])', { timeout: WAIT_MS });
    check(true, 'with tokens, the page asks for one');
    await page.type('#token', wrongToken);
    await page.click('#token-form button[type=submit]');
    await page.waitForFunction(
      () => !document.querySelector('#token-form').hidden && /operator/.test(document.querySelector('#token-error').textContent),
      { timeout: WAIT_MS });
    const said = await page.$eval('#token-error', (e) => e.textContent);
    check(/operator/.test(said), 'a token without the operator scope is refused: "' + said + '"');
    await page.$eval('#token', (e) => { e.value = ''; });
    await page.type('#token', operatorToken);
    await page.click('#token-form button[type=submit]');
    await page.waitForSelector('#token-form[hidden]', { timeout: WAIT_MS });
    refusalsExpected = false;
  }

  await page.waitForFunction(
    (n) => document.querySelectorAll('#sessions tbody tr[data-session-id]').length >= n,
    { timeout: WAIT_MS }, expected);
  check(true, `${expected} session rows rendered`);

  // The rows agree with the bridge (sessions come and go between flights:
  // retry until one page poll and one API answer see the same set).
  let agreed = false;
  for (let i = 0; i < 25 && !agreed; i++) {
    const rows = await rowsOf(page);
    const answer = await api('api/sessions');
    const byId = new Map((answer.body.sessions || []).map((s) => [s.session_id, s]));
    agreed = answer.status === 200 && rows.length === byId.size && rows.every((r) => {
      const s = byId.get(r.id);
      return s && r.label === s.session_label && r.owner === s.owner &&
        ('CONTROL_MODE_' + r.mode === s.mode || r.mode === 'UNSPECIFIED') &&
        r.buttons.join(',') === 'HOLD,RESUME,ABORT' &&
        [r.along, r.cross, r.alt].every((v) => Number.isFinite(Number(v))) &&
        /^\d+(\.\d)? \/ \d+(\.\d)?$/.test(r.time);
    });
    if (!agreed) await new Promise((r) => setTimeout(r, 200));
  }
  check(agreed, 'each row shows its session as /api/sessions does (id, label, owner, mode, errors, buttons)');

  // The map: a vehicle (position and heading) per session, and the
  // reference path of every session that has tracked (placed by its origin).
  await page.waitForFunction(() => {
    const groups = [...document.querySelectorAll('#map g[data-session-id]')];
    const rows = [...document.querySelectorAll('#sessions tbody tr[data-session-id]')];
    const tracked = rows.filter((r) => ['TRACKING', 'HOLDING'].includes(r.querySelector('td.mode').textContent));
    const group = (id) => groups.find((g) => g.dataset.sessionId === id);
    return groups.length === rows.length && tracked.length > 0 &&
      groups.every((g) => g.querySelector('circle.vehicle') && g.querySelector('line.heading')) &&
      tracked.every((r) => group(r.dataset.sessionId)?.querySelector('path.reference'));
  }, { timeout: WAIT_MS });
  check(true, 'the top view draws every vehicle with its heading, and the reference path of each that tracked');
  // Let the flown paths grow for the screenshot.
  await page.waitForFunction(
    () => document.querySelectorAll('#map path.flown').length >= 1,
    { timeout: WAIT_MS });
  await new Promise((r) => setTimeout(r, 3000));

  // HOLD a tracking session with time to spare.
  let target = null;
  for (let i = 0; i < 100 && !target; i++) {
    const rows = await rowsOf(page);
    target = rows.find((r) => {
      const [t, T] = r.time.split('/').map(Number);
      return r.mode === 'TRACKING' && T - t > 3;
    });
    if (!target) await new Promise((r) => setTimeout(r, 200));
  }
  check(Boolean(target), 'a tracking session to hold: ' + (target ? target.id + ' ' + target.label : 'none'));
  if (target) {
    await page.click(`#sessions tr[data-session-id="${target.id}"] button[data-action="HOLD"]`);
    await page.waitForFunction(
      (id) => document.querySelector(`#sessions tr[data-session-id="${id}"] td.mode`)?.textContent === 'HOLDING',
      { timeout: WAIT_MS }, target.id);
    check(true, `pressing HOLD turned ${target.id}'s row to HOLDING`);
    const message = await page.$eval('#message', (e) => e.textContent);
    check(/HOLD accepted/.test(message), 'the page says the command was taken: "' + message + '"');
    const s = (await api('api/sessions')).body.sessions.find((x) => x.session_id === target.id);
    check(s && s.mode === 'CONTROL_MODE_HOLDING', `the server holds ${target.id} (ListSessions mode ${s && s.mode})`);
  }
  await new Promise((r) => setTimeout(r, 1000));
  if (process.env.SCREENSHOT) {
    await page.$eval('#table-section .scroll', (e) => { e.scrollLeft = 0; });
    await page.screenshot({ path: process.env.SCREENSHOT, fullPage: true });
    console.log('screenshot: ' + process.env.SCREENSHOT);
  }
  check(errors.length === 0, 'no script errors and no failed requests on the page' + (errors.length ? ': ' + errors.join('; ') : ''));
} finally {
  await browser.close();
}
if (failures) {
  console.log(`${failures} check(s) failed`);
  process.exit(1);
}
console.log('fleet page: all checks passed');
